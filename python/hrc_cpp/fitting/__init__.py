"""Fitting a cell model from demonstrations (paper 000 §III.B-C): the SKT and work-time
fitters (fit), HMMs on the C++ kernel (hmm), and the fit quality on recorded data (evaluate)."""
