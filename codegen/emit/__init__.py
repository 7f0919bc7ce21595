"""Emission: CasADi law Functions -> instruction list (walk) -> float or fixed-point C (Jinja)."""
from quadgen.codegen.emit.sources import NUMERICS, law_sources

__all__ = ["NUMERICS", "law_sources"]
