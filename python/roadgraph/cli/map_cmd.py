"""CLI commands of this group (not written yet)."""


def register(sub) -> None:  # noqa: ANN001
    pass
