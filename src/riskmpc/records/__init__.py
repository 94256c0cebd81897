"""What a run leaves on disk and how it is read back: the run directory (`run_dir`: summary,
steps table, audit record), its metrics (`metrics`), the journal written while it runs
(`journal`), the flight log (`flight`) and the replay of one recorded period (`replay`)."""
