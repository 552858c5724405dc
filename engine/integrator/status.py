"""Integer status codes a case ends with; they become the ``_status`` column."""
OK = 0
STEP_TOO_SMALL = 1
MAX_STEPS = 2
DIVERGED = 3
NONFINITE = 4
FAILED = 5  # set outside the kernels, when Python itself failed on a case
STATUS_NAMES = ("ok", "step_too_small", "max_steps", "diverged", "nonfinite", "failed")


def status_counts(status) -> dict[str, int]:
    """How many cases ended with each status, by name (statuses that did not occur left out)."""
    counts = [0] * len(STATUS_NAMES)
    for code in status:
        counts[int(code)] += 1
    return {name: n for name, n in zip(STATUS_NAMES, counts) if n}
