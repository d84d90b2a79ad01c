"""The `uncgrasp-*` commands, one module each, in LeRobot's shape (`lerobot.scripts`): an
`@parser.wrap()` entry that takes the command's config and a `main()` the console script calls.
The work itself lives in the domain modules (`online.run`, `eval.run`, `robot.record`, ...).

Every command exits 0 when it succeeds, 2 when its flags or config file are refused (with the
reason) and 1 when the run fails.
"""
