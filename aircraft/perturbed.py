"""An airframe's plant off its model: mass, inertia and actuator lag scaled, for robustness studies.

JSBSim reads mass and inertia from the aircraft file only (their properties are read-only), so
a perturbed plant flies a copy of the airframe's folder whose numbers are scaled: the mass
(``<emptywt>``), the moments and product of inertia (``<ixx>`` … ``<ixz>``), and the actuators'
time constants (every ``<lag>`` of a servo, divided by the scale; every rotor inertia property,
``…-inertia-kgm2``, multiplied by it: a rotor's lag is its inertia). Only the plant flies it: the
design, its trim and its start stay the nominal airframe's, which is the point of such a study.

The copies are kept in the artefact cache (``common.artefact.cache_dir()/perturbed``), one per
airframe and scales, written once (temporary name, then renamed: concurrent runs on one machine
may make the same copy).
"""

from __future__ import annotations

import dataclasses
import hashlib
import os
import re
import shutil
import tempfile
from pathlib import Path
from typing import Any

from common.artefact import cache_dir

_NUMBER = r"(?P<number>[-+0-9.eE]+)"
_MASS = re.compile(r'(?P<head><emptywt unit="KG">\s*)' + _NUMBER + r"(?P<tail>\s*</emptywt>)")
_INERTIA = re.compile(r'(?P<head><(?P<tag>ixx|iyy|izz|ixy|ixz|iyz) unit="KG\*M2">\s*)' + _NUMBER
                      + r"(?P<tail>\s*</(?P=tag)>)")
_LAG = re.compile(r"(?P<head><lag>\s*)" + _NUMBER + r"(?P<tail>\s*</lag>)")
_ROTOR_INERTIA = re.compile(r'(?P<head><property value=")' + _NUMBER
                            + r'(?P<tail>"> propulsion/[a-z-]*inertia-kgm2 </property>)')
_INERTIA_FIELDS = ("ixx_kgm2", "iyy_kgm2", "izz_kgm2", "ixz_kgm2")


def _scaled_xml(text: str, mass: float, inertia: float, lag: float) -> str:
    def scale_number(factor: float) -> Any:
        return lambda m: f"{m['head']}{float(m['number']) * factor!r}{m['tail']}"

    text = _MASS.sub(scale_number(mass), text)
    text = _INERTIA.sub(scale_number(inertia), text)
    text = _LAG.sub(scale_number(1.0 / lag), text)   # JSBSim's lag is 1 / time constant
    return _ROTOR_INERTIA.sub(scale_number(lag), text)


def perturbed_params(params: Any, mass_scale: float = 1.0, inertia_scale: float = 1.0,
                     lag_scale: float = 1.0) -> Any:
    """``params`` (an airframe's parameter set, with its ``folder`` and ``name``) for a plant whose
    mass, inertia and actuator time constants are the model's times the scales; ``params``
    itself when every scale is 1."""
    if mass_scale == inertia_scale == lag_scale == 1.0:
        return params
    for name, value in (("mass", mass_scale), ("inertia", inertia_scale), ("lag", lag_scale)):
        if not value > 0.0:
            raise ValueError(f"{name} scale {value} must be > 0")
    source = Path(params.folder)
    files = sorted(p for p in source.iterdir() if p.is_file() and p.suffix in (".xml", ".csv"))
    digest = hashlib.sha256(repr((mass_scale, inertia_scale, lag_scale)).encode())
    for f in files:
        digest.update(f.name.encode() + f.read_bytes())
    # JSBSim finds <root>/<aircraft path>/<name>/<name>.xml: the copy is a folder of that name
    folder = cache_dir() / "perturbed" / f"{params.name}-{digest.hexdigest()[:16]}" / source.name
    if not (folder / f"{params.name}.xml").is_file():
        folder.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=".tmp-", dir=folder.parent))
        for f in files:
            if f.suffix == ".xml":
                (tmp / f.name).write_text(_scaled_xml(f.read_text(), mass_scale, inertia_scale, lag_scale))
            else:
                shutil.copy(f, tmp / f.name)
        try:
            os.rename(tmp, folder)
        except OSError:   # another run made it first: theirs is the same
            shutil.rmtree(tmp, ignore_errors=True)
    changes: dict[str, Any] = {"folder": folder, "mass_kg": params.mass_kg * mass_scale}
    for name in _INERTIA_FIELDS:
        if hasattr(params, name):
            changes[name] = getattr(params, name) * inertia_scale
    return dataclasses.replace(params, **changes)
