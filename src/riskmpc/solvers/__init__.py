"""The numerical solvers under the controllers: the dense QP of the halfspace path (DAQP,
`qp`) and the CasADi NLP builder of the NLP path (`nlp`). They know nothing of robots."""
