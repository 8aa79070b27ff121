"""Variants of the shipped scenarios for the tests (plain functions; no ROS)."""

from pathlib import Path

from cdpr_accuracy.model.scenario import parse_yaml

CONFIG = Path(__file__).resolve().parents[2] / "config"


def planar(unc: dict, analysis: dict | None = None) -> dict:
    """The published planar scenario (config/merlet2019_planar.yaml) as a dict, with
    ``unc`` merged into its uncertainty and ``analysis`` into its analysis options."""
    d = parse_yaml((CONFIG / "merlet2019_planar.yaml").read_text())
    d["uncertainty"].update(unc)
    d["analysis"].update(analysis or {})
    return d
