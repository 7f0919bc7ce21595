"""The fixed-point back end: Q formats, interpolated tables, per-instruction code and bounds, the precision allocation."""
