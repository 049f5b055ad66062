"""Runs: the only place that wires a source of observations (simulator, bag, robot) to the agent or the
prior builder."""
