"""``roadgraph demo``: the main job on an embedded default (written later)."""


def register(sub) -> None:  # noqa: ANN001
    pass
