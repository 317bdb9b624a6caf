"""The manual's generated tables are the code's (quick): every ``<!-- generated: NAME -->`` block of
README.md and docs/*.md equals what :mod:`hubev_gym.tools.docs_tables` makes of the code now, so a
new env id, action mode, policy, metric or command fails here until the pages are regenerated
(``python -m hubev_gym.tools.docs_tables --write``)."""

from __future__ import annotations

import re

import numpy as np
import pytest

from hubev_gym.tools import docs_tables

PAGES = docs_tables.pages()


@pytest.fixture(scope="module")
def made() -> dict[str, str]:
    return {name: make() for name, make in docs_tables.BLOCKS.items()}


def page_blocks() -> list[tuple[str, str, str]]:
    return [
        (p.relative_to(docs_tables.ROOT).as_posix(), name, content)
        for p in PAGES
        for name, content in docs_tables.blocks_in(p.read_text(encoding="utf-8"))
    ]


@pytest.mark.parametrize(("page", "name", "content"), page_blocks(), ids=lambda v: v if len(v) < 40 else "")
def test_generated_block_is_current(made, page, name, content):
    assert name in made, f"{page}: unknown block {name!r}"
    assert content == made[name], (
        f"{page}: block {name!r} is stale; run python -m hubev_gym.tools.docs_tables --write"
    )


def test_every_block_is_on_a_page():
    """Each generator's table stands somewhere (no generator without its page)."""
    assert {name for _, name, _ in page_blocks()} == set(docs_tables.BLOCKS)


def test_the_environments_page_names_every_registered_id():
    import gymnasium as gym

    import hubev_gym  # noqa: F401 - registers the ids
    from hubev_gym.envs import env_ids

    text = (docs_tables.ROOT / "docs" / "environments.md").read_text(encoding="utf-8")
    registered = [i for i in gym.registry if i.startswith("HubEV-")]
    assert sorted(registered) == sorted(env_ids())
    for env_id in registered:
        assert f"`{env_id}`" in text, env_id


def test_the_metrics_table_names_every_episode_metric():
    """The metrics block (from the :mod:`hubev_gym.metrics` docstring) lists every key the episode
    metrics have, per-wheel keys as ``<wheel>``."""
    from hubev_gym.metrics import EpisodeMetrics
    from hubev_gym.plant.vehicle import EnergyTotals

    z = np.zeros(4)
    keys = EpisodeMetrics().result(EnergyTotals(z, z, z, z, 0.0, 0.0, 0.0), "completed", 1.0, 1.0)
    table = docs_tables.metrics()
    listed = set(re.findall(r"`(\w+(?:<wheel>)?)`", table.split("\n\n")[0]))
    for key in keys:
        generic = re.sub(r"_(fl|fr|rl|rr)$", "_<wheel>", key)
        assert key in listed or generic in listed or key in table, key


def test_stale_blocks_are_found_and_rewritten(tmp_path, monkeypatch):
    """The check names a stale block, and the write puts the generated content back."""
    page = tmp_path / "README.md"
    page.write_text("x\n<!-- generated: termination-reasons -->\nold\n<!-- end generated -->\ny\n")
    (tmp_path / "docs").mkdir()
    monkeypatch.setattr(docs_tables, "ROOT", tmp_path)
    assert docs_tables.stale_pages() == ["README.md: termination-reasons"]
    assert docs_tables.main(["--write"]) == 0
    assert docs_tables.stale_pages() == []
    assert "`spin_out` | terminated" in page.read_text()
    assert docs_tables.main(["--check"]) == 0
