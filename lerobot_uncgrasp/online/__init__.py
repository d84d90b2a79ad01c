"""Online grasp learning on Ray: actors -> replay -> a learner (the vectorised ensemble, or one per agent) -> parameter buffer -> actors.

Entry point: `uncgrasp-online` (`lerobot_uncgrasp.scripts.uncgrasp_online:main`); `run_online(OnlineConfig)` from Python.
"""
