"""Readable numpy references for the native code, used by the tests and the speed benchmarks only."""
