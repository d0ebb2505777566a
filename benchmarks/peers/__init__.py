"""Peer implementations of the inelastic Maxwell Monte Carlo, for benchmarks only."""
