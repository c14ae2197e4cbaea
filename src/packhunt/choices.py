"""The world's named choices and the error of a value outside what is allowed, in plain Python (no jax, no numpy), so
that a command line can offer and refuse them before anything heavy loads. :mod:`packhunt.params` re-exports each
name; import them from there unless a module must stay light (the CLI's parsers, :mod:`packhunt.assignments`)."""

ACTION_SPACES = ("bio", "original")  # the 9 bio-inspired actions, the 5 original ones (§3.3.1, §4.2)
SCENARIOS = ("group", "swarm")  # one group of 4 (Table 4), groups of 4 in zones (Table 5)
MODES = ("greedy", "sampled")  # how a learned policy picks its action: argmax, or a draw from its distribution
SWARM_GROUPS = 3  # the swarm's groups of 4 when none are given: the paper's swarm of 12 (Table 5)


def scenario_of(groups: int) -> str:
    """The scenario of a world of ``groups`` groups of 4: 'group' for one, 'swarm' for more (how the layers above the
    env name the world a policy plays, from its group count)."""
    return "group" if groups == 1 else "swarm"


def default_groups(scenario: str) -> int:
    """The groups of 4 of ``scenario`` when none are given: 1 for the group, :data:`SWARM_GROUPS` for the swarm."""
    return SWARM_GROUPS if scenario == "swarm" else 1


class ConfigError(ValueError):
    """A parameter, an option or an input file is out of its allowed range."""
