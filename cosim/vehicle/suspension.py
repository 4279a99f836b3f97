"""What a suspension template gives the assembly: the MJCF of one corner from its axle table.

A template is a module with ``TABLE`` (the keys of its ``[multibody.<axle>]`` table besides
``template`` and the strut's, each with the shape of its value: () a number, (3,) a point or
vector, (5, 3) five points) and ``corner_xml``. Every template builds the same interface to
the rest of the car: sites ``body_<c>`` (the chassis point at the design wheel centre) and
``wheel_centre_<c>`` (on the part that carries the hub), the hub body ``hub_<c>`` holding the
tire's wheel, the strut from ``strut.body_xml`` with its lower end closed by ``strut.end_xml``,
and joints whose names end in ``_<c>`` (``cosim.vehicle.linkage`` finds a corner's DOFs by that).
Hardpoints are in the chassis frame at design (``cosim.vehicle.geometry``), left side stored.
A front template with tie rods (``tie_rod_inner`` in its ``TABLE``) also takes ``rack=True``:
its tie rods then end at the sites ``tie_rod_inner_<c>`` of the steering rack
(``cosim.vehicle.steering``), which the assembly adds, instead of chassis sites.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

from cosim.vehicle.bushing import Bushing, TopMount
from cosim.vehicle.strut import StrutSetting


@dataclass(frozen=True)
class CornerXml:
    """One corner's MJCF: bodies inside ``chassis``, ``<equality>`` and ``<tendon>`` entries."""

    body: str
    equality: str
    tendons: str


class SuspensionTemplate(Protocol):
    #: the axle table's keys and value shapes (the strut's and ``template`` aside)
    TABLE: dict[str, tuple[int, ...]]

    def corner_xml(
        c: str,
        geo: dict,
        wheel: str,
        strut: StrutSetting,
        *,
        bushings: Bushing | None = None,
        top_mount: TopMount | None = None,
    ) -> CornerXml:
        """Corner ``c`` from the axle table ``geo``; ``wheel`` is the wheel body's MJCF
        (``tire.wheel_xml``), put inside ``hub_<c>``; ``bushings`` and ``top_mount``
        (``cosim.vehicle.bushing``): the compliant pivots, None: ideal joints."""
