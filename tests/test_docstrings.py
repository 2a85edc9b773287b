"""Every env's docstring tables agree with its code (the slip Gymnasium's own envs make)."""

import inspect
import re

import pytest

from tt_envs.envs.options import doc_sections, table_rows
from tt_envs.registry import ROBOTS

ENVS = [r.env_class() for r in ROBOTS]


def _table(doc: str, heading: str) -> list[list[str]]:
    # The reader the docs site's env pages use too (docs/_ext/tt_docs.py): what passes here is what they show.
    return table_rows(doc_sections(doc)[heading])[1:]  # drop the header


def _literal(cell: str):
    cell = cell.strip("`")
    if cell == "None":
        return None
    if cell in ("True", "False"):
        return cell == "True"
    if cell.startswith('"'):
        return cell.strip('"')
    return float(cell)


@pytest.mark.parametrize("cls", ENVS)
def test_arguments_table_lists_every_keyword_with_its_default(cls):
    params = cls.keywords()  # the robot's own keywords and the shared ones (envs/options.py), with defaults
    own = {k for k, p in inspect.signature(cls.__init__).parameters.items() if p.kind is p.POSITIONAL_OR_KEYWORD}
    assert own - {"self"} <= set(params)
    documented = {}
    for row in _table(cls.__doc__, "Arguments"):
        names = [n.strip() for n in row[0].split(",")]
        defaults = [d.strip() for d in row[1].split(",")] if len(names) > 1 else [row[1]]
        for name, default in zip(names, defaults, strict=True):
            documented[name] = _literal(default)
    assert set(documented) == set(params), set(documented) ^ set(params)
    for name, default in params.items():
        assert documented[name] == default, f"{name}: docstring says {documented[name]!r}, code {default!r}"


@pytest.mark.parametrize("cls", ENVS)
def test_observation_table_matches_layout(cls):
    env = cls()
    rows = _table(cls.__doc__, "Observation Space")
    layout = env.observation_layout
    assert [r[0] for r in rows] == [name for name, _, _ in layout]
    k = len(env.action_gains)
    sizes = [size for _, size, _ in layout]
    assert [int(r[1]) if r[1] != "k" else k for r in rows] == sizes
    base = int(re.search(r"Box\(-inf, inf, \((\d+) \+ k,\)", cls.__doc__).group(1))
    assert base + k == env.observation_space.shape[0]


def _controller_words(cls) -> list[str]:
    row = next(r for r in _table(cls.__doc__, "Arguments") if r[0] == "controller")
    return re.findall(r'``"(\w+)"``', row[1] + " " + row[2])


@pytest.mark.parametrize("cls", ENVS)
def test_controller_row_and_action_gains_are_the_controller_table(cls):
    """The Arguments row names the table's controllers (default first), and the Action Space text
    gives each its action gains, in the table's order of both."""
    assert _controller_words(cls) == list(cls.controllers)
    text = " ".join(doc_sections(cls.__doc__)["Action Space"].split())
    listing = text[text.index("action_gains``):"):text.index("Gains for the agent step")]
    documented = {}
    for names, gains in re.findall(r"(\w+(?: and \w+)*) ``\[([^\]]*)\]``", listing):
        for name in names.split(" and "):
            documented[name] = tuple(g.strip() for g in gains.split(","))
    assert documented == {name: spec.action_gains for name, spec in cls.controllers.items()}
