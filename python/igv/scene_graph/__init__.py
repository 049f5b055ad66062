"""Prior knowledge (paper Sec. II-A): labelled point clouds -> anchor instances -> 3D scene graph.

Modules: ``builder`` (labelled RGB-D frames from any labeller -> anchors -> scene graph),
``instances`` (native clustering and cross-frame merging), ``graph`` (the SceneGraph data model, edge
rules, versioned JSON, frame transforms), ``schema`` (the published file format: pydantic models, JSON
Schema, validation on load; ``docs/scene_graph.md``), ``rooms`` (room segmentation of an explored
map), ``igm`` (the information gain map), ``sizes`` (category size priors), ``plot`` (top-down figures),
``cli`` (``igv prior``). Nothing here imports the simulator except ``cli``; the simulator's tour,
labeller and ground-truth evaluation live in the simulator package (``tour``, ``labeller``,
``prior_eval``), their wiring in ``igv.runs.prior``; the bag and frames sources in
``igv.runs.prior_from_data``.
Submodules are imported on demand so that ``graph`` works without the native extension.
"""
