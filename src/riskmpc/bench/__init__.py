"""`riskmpc bench`: the solve-time benchmarks (`benchmarks`) and the paper's own stack they
are compared with (`paper_stack`: IPOPT through do-mpc's formulation)."""
