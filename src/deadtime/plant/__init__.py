"""Plants: rational G(s) with an exact input delay, a parser, and a catalog."""

from deadtime.plant.catalog import (
    G1,
    G2,
    G3,
    PAPER_PLANTS,
    catalog_names,
    fopdt,
    get_plant,
    integrating,
    sopdt,
    unstable_fopdt,
)
from deadtime.plant.interop import from_control, to_control
from deadtime.plant.model import Plant, format_plant
from deadtime.plant.parser import PlantSyntaxError, parse_plant

__all__ = [
    "G1",
    "G2",
    "G3",
    "PAPER_PLANTS",
    "Plant",
    "PlantSyntaxError",
    "catalog_names",
    "fopdt",
    "format_plant",
    "from_control",
    "get_plant",
    "integrating",
    "parse_plant",
    "sopdt",
    "to_control",
    "unstable_fopdt",
]
