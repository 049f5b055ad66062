"""The benchmark simulator (DESIGN.md, "Simulator and benchmark").

Worlds: ``procthor.load_procthor``, ``gibson.load_gibson`` -> ``world.World``; temporal change:
``change.relocate``; episodes: ``episodes.generate_episodes`` / ``load_episodes``; the environment:
``env.make_env``; scoring: ``metrics``; figures: ``render.render_topdown``; camera and geodesics:
``camera.Camera``, ``geodesic.geodesic_distance``. Modules import lazily (nothing here loads numpy).
"""
