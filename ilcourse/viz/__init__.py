"""Looking at results: ``ilcourse.viz.plots`` (matplotlib figures) and ``ilcourse.viz.meshcat``
(3D replays of rollouts, the expert shown as a ghost beside the learner), and ``ilcourse.viz.paths``
(Steer paths from above, 02b).

Import the submodule you need; importing this package imports and starts nothing.
"""
