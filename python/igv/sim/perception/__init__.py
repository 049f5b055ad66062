"""The simulator's perception backends: they read the rendered frame's ground-truth layers
(:class:`~igv.sim.observation.SimObservation`) and the world, and add seeded noise.

:class:`CaptionEmbeddingScorer` (a captioner stand-in scored with the MiniLM text embedder),
:class:`OracleScorer` and :class:`SimDetector` implement the robot-side interfaces of
``igv.perception.base``; a robot uses the real backends there instead.
"""
