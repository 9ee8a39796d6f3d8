"""The machine a benchmark ran on, for its JSON output."""

import os
import platform


def machine(**extra) -> dict:
    """CPU count, Python, platform and load average (the benchmarks' ``"machine"`` entry)."""
    return {
        "cpus": os.cpu_count(),
        "python": platform.python_version(),
        "platform": platform.platform(),
        "load_average": [round(x, 2) for x in os.getloadavg()],
        **extra,
    }
