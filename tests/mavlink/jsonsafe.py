"""What the client scripts share: their reports as JSON, which has no NaN."""
import math


def plain(value):
    """JSON has no NaN: an unset parameter (NaN) is written as null."""
    if isinstance(value, float) and math.isnan(value):
        return None
    if isinstance(value, dict):
        return {k: plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    return value
