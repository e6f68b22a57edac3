"""Process models with an exact delay from test data (``docs/identification.md``)."""

from deadtime.identify.data import Record, check_record, load_csv
from deadtime.identify.fit import (
    Identification,
    Whiteness,
    delay_range_hint,
    identify,
    identify_record,
)
from deadtime.identify.models import MODEL_NAMES, MODELS, ProcessModel, get_model

__all__ = [
    "MODELS",
    "MODEL_NAMES",
    "Identification",
    "ProcessModel",
    "Record",
    "Whiteness",
    "check_record",
    "delay_range_hint",
    "get_model",
    "identify",
    "identify_record",
    "load_csv",
]
