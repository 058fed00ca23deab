"""Where the genuine PartNet-Mobility fixture is: ``$CA2T_SHARED/fixtures/partnet-mobility-3763``
when that variable is set, else ``shared/`` beside the checkout (how CI lays it out)."""
import os
from pathlib import Path

NAME = "partnet-mobility-3763"


def fixture_dir() -> Path:
    shared = os.environ.get("CA2T_SHARED")
    root = Path(shared) if shared else Path(__file__).resolve().parents[2] / "shared"
    return root / "fixtures" / NAME


FIXTURE = fixture_dir()
