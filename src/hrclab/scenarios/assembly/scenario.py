"""The three-agent assembly's entry in the scenario registry (:mod:`hrclab.scenarios.registry`).

Every part lives in this folder (``docs/adding-a-scenario.md`` walks through it).
"""

from pathlib import Path

from hrclab.scenarios.registry import Scenario, register

SCENARIO = register(
    Scenario(
        name="assembly",
        title="A human, a fast arm and a slow mobile manipulator share one small assembly",
        paper="Zakaria et al. 2021, changeable metrics (CM §3-4) with n = 3 agents",
        docs="adding-a-scenario.md",
        agents=("human", "arm", "mobile"),
        config="hrclab.scenarios.assembly.config:AssemblyConfig",
        make="hrclab.scenarios.assembly.task:AssemblyTask",
        envs={"hrclab/Assembly-v0": "hrclab.scenarios.assembly.env:AssemblyEnv"},
        live="hrclab.scenarios.assembly.live:SPEC",
        catalogue=Path(__file__).resolve().parent,  # messages.en.json, messages.de.json: assembly.*
        report="hrclab.scenarios.assembly.report:report",
        cli="hrclab.scenarios.assembly.cli:app",
        cli_help="The three-agent assembly: the SPNE plan for metric weights (CM §3-4).",
        cli_commands={  # the first paragraph of each command's help (tests/cli/test_cli_index.py)
            "solve": "The SPNE plan of the team for these weights: who fits which part in each iteration.",
        },
    )
)
