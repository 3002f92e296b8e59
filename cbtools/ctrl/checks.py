"""What the CTRL stages accept beyond a field's range, shared by the methods' configs and
stages: the camera views and the most scenes a stage makes or learns in."""

from __future__ import annotations

from cbtools.ctrl import names as N

MAX_SCENES = 5000


def parse_views(text: str, flag: str = "--views") -> tuple[str, ...]:
    """'iso,bottom' -> ('iso', 'bottom'); ValueError naming an unknown or repeated view."""
    if not isinstance(text, str):
        raise ValueError(f"{flag} must be a comma-separated list of views, got {text!r}")
    views = tuple(v.strip() for v in text.split(",") if v.strip())
    if not views:
        raise ValueError(f"{flag} is empty; expected some of {', '.join(N.VIEWS)}")
    for v in views:
        if v not in N.VIEWS:
            raise ValueError(f"{flag}: unknown view {v!r}; expected some of {', '.join(N.VIEWS)}")
    if len(set(views)) != len(views):
        raise ValueError(f"{flag}: a view is named twice in {text!r}")
    return views
