"""Deprecated: `parachute-glide footprint` (this shim goes in the next release)."""
from parachute_glide.cli import deprecated_script
if __name__ == "__main__": raise SystemExit(deprecated_script("landing_footprint", "footprint"))
