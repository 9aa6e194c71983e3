"""MkDocs hook: the environment page's spec, generated from the environment itself.

``docs/environment.md`` holds the marker ``<!-- env-spec -->``; at build time this hook
replaces it with the sections of ``TendonWalkerEnv``'s docstring (action space, observation
space, rewards, starting state, episode end, ...), the observation blocks of
``env.unwrapped.observation_structure`` and the keyword table of
``tendon_walker_env.config.env_arguments_table()``, the way Gymnasium builds its environment
pages from their docstrings.  Only public paths are imported (``gymnasium.make`` and the
config module), so the hook does not depend on where the env class lives.
"""

from __future__ import annotations

import inspect
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
if str(ROOT) not in sys.path:
    # The page documents this checkout's package, whichever copy is installed.
    sys.path.insert(0, str(ROOT))

MARKER = "<!-- env-spec -->"
PAGE = "environment.md"
SKIPPED_SECTIONS = {"Arguments", "Version History"}
"""Docstring sections the page builds otherwise: the keyword table comes straight from the
config, and release history belongs in the changelog."""


def _markdown(text: str) -> str:
    """The docstring's reST-isms as Markdown: ``literal`` -> `literal`, :role:`x` -> `x`."""
    text = re.sub(r"``([^`]+)``", r"`\1`", text)
    text = re.sub(r":[a-z]+:`~?([^`]+)`", r"`\1`", text)
    # "[0, weight] [-]" would read as a reference link to "-": the unit "[-]" is literal.
    return text.replace("[-]", "\\[-\\]")


def _sections(doc: str) -> list[tuple[str, str]]:
    """``(title, body)`` for each ``## Title`` section of a Gymnasium-style env docstring."""
    doc = inspect.cleandoc(doc)
    parts = re.split(r"^## (.+)$", doc, flags=re.MULTILINE)
    return [(parts[i].strip(), parts[i + 1].strip()) for i in range(1, len(parts), 2)]


def _observation_table(structure: dict[str, slice]) -> str:
    lines = ["| block | indices | size |", "|---|---|---|"]
    for name, block in structure.items():
        size = block.stop - block.start
        indices = str(block.start) if size == 1 else f"{block.start}-{block.stop - 1}"
        lines.append(f"| `{name}` | {indices} | {size} |")
    return "\n".join(lines)


def env_spec() -> str:
    """The generated Markdown that replaces the marker."""
    import gymnasium

    import tendon_walker_env  # noqa: F401  (registers TendonWalker-v0)
    from tendon_walker_env.config import env_arguments_table
    from tendon_walker_env.tasks.reward_terms import term_table

    env = gymnasium.make("TendonWalker-v0")
    try:
        walker = env.unwrapped
        structure = dict(walker.observation_structure)
        doc = type(walker).__doc__ or ""
        action_space, observation_space = env.action_space, env.observation_space
    finally:
        env.close()
    out = []
    for title, body in _sections(doc):
        if title in SKIPPED_SECTIONS:
            continue
        out.append(f"## {title}\n\n{_markdown(body)}")
        if title == "Observation Space":
            out.append(
                "### Observation blocks\n\n"
                'From `gymnasium.make("TendonWalker-v0").unwrapped.observation_structure` '
                "(default keywords: observation "
                f"`Box(low, high, {observation_space.shape}, {observation_space.dtype})`, "
                f"action `{action_space}`):\n\n{_observation_table(structure)}"
            )
    out.append(
        "## Arguments\n\n"
        '`gymnasium.make("TendonWalker-v0", **kwargs)`; every keyword is checked at '
        "construction (`ValueError` naming it, its value and what is allowed; an unknown "
        "keyword is an error). The keywords are the fields of the sections of the frozen "
        "`tendon_walker_env.config.EnvConfig` (kept as `env.unwrapped.config`), flat, plus "
        "`render_mode`; this table is `tendon_walker_env.config.env_arguments_table()` with "
        "the registered reward terms (`tendon_walker_env.tasks.reward_terms.term_table()`):\n\n"
        + _markdown(env_arguments_table(term_table()))
    )
    out.append("## Version History\n\n- v0: first release (see the [changelog](changelog.md)).")
    return "\n\n".join(out)


def on_page_markdown(markdown: str, page, config, files) -> str:
    if page.file.src_uri != PAGE:
        return markdown
    if MARKER not in markdown:
        raise ValueError(f"{PAGE}: the marker {MARKER} is missing")
    return markdown.replace(MARKER, env_spec())
