"""Critical-situation detection: margins to the limits and the events they give.

- :mod:`~gripwatch.detection.thresholds`: the thresholds file (``load_thresholds``) and the
  fixed definition of a true episode (``load_truth_thresholds``);
- :mod:`~gripwatch.detection.margins`: signed margins, positive safe, zero at the limit;
- :mod:`~gripwatch.detection.detector`: ``detect`` (batch), ``Detector`` (streaming),
  ``true_events``, ``score_events``, ``evaluate``.
"""

from gripwatch.detection.detector import (
    KINDS,
    Detector,
    Event,
    detect,
    evaluate,
    event_from_record,
    events_frame,
    format_scores,
    save_events,
    score_events,
    true_events,
)
from gripwatch.detection.margins import Margins, estimate_margins, static_wheel_loads, true_margins
from gripwatch.detection.thresholds import (
    Thresholds,
    ThresholdsFileError,
    load_thresholds,
    load_truth_thresholds,
)

__all__ = [
    "KINDS",
    "Detector",
    "Event",
    "Margins",
    "Thresholds",
    "ThresholdsFileError",
    "detect",
    "estimate_margins",
    "evaluate",
    "event_from_record",
    "events_frame",
    "format_scores",
    "load_thresholds",
    "load_truth_thresholds",
    "save_events",
    "score_events",
    "static_wheel_loads",
    "true_events",
    "true_margins",
]
