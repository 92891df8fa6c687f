"""A robot's URDF reduced to its kinematics, as the single-frame libraries (TRAC-IK, the
Robotics Toolbox) are given it."""

from __future__ import annotations

from xml.etree import ElementTree

KINEMATIC_ELEMENTS = ("link", "joint")  # what the libraries' URDF parsers need of a robot


def kinematic_urdf(text: str) -> str:
    """A URDF text with only its links and joints, without their visual and collision
    elements: no mesh to resolve, and nothing the libraries' own parsers may refuse (the
    Toolbox's rejects a ``<transmission>`` naming a joint it does not know, e.g. Talos')."""
    root = ElementTree.fromstring(text)
    for child in list(root):
        if child.tag not in KINEMATIC_ELEMENTS:
            root.remove(child)
        elif child.tag == "link":
            for geometry in child.findall("visual") + child.findall("collision"):
                child.remove(geometry)
    return ElementTree.tostring(root, encoding="unicode")
