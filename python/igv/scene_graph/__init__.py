"""Prior knowledge (paper Sec. II-A): labelled point clouds -> anchor instances -> 3D scene graph.

Modules: ``instances`` (native clustering and cross-frame merging), ``graph`` (the SceneGraph
data model, edge rules, versioned JSON), ``rooms`` (room segmentation of an explored map),
``plot`` (top-down figure), ``reference`` (independent numpy/scipy clustering for checks).
Submodules are imported on demand so that ``graph`` works without the native extension.
"""
