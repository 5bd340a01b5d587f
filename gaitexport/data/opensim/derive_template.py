"""Derive gait2392_skeleton.osim (shipped beside this script) from OpenSim's Gait2392 model.

Run at development time only, from the repository root (the package never reads ../shared):

    python gaitexport/data/opensim/derive_template.py ../shared/data/opensim-models/gait2392_millard2012muscle.osim

Kept from the model: its bodies (with their masses, inertias and bone meshes), joints, coordinates
and frames, credits and publications. Removed: the muscles (the ForceSet's objects and groups), the comments,
the ground's treadmill mesh. gaitexport.export.osim scales a copy of it to each target.
Gait2392 is licensed CC BY 3.0 (Delp et al. 1990; Anderson and Pandy 1999, 2001; see its credits).
"""

import sys
import xml.etree.ElementTree as ElementTree
from pathlib import Path


def derive(source: Path, destination: Path) -> None:
    tree = ElementTree.parse(source)  # a trusted file of the OpenSim distribution
    model = tree.getroot().find("Model")
    for folder in (model.find("ForceSet/objects"), model.find("ForceSet/groups")):
        for item in list(folder):
            folder.remove(item)
    geometry = model.find("Ground/attached_geometry")
    for mesh in list(geometry):
        geometry.remove(mesh)
    model.set("name", "gait2392_skeleton")
    ElementTree.indent(tree, space="\t")
    tree.write(destination, encoding="UTF-8", xml_declaration=True)


if __name__ == "__main__":
    derive(Path(sys.argv[1]), Path(__file__).with_name("gait2392_skeleton.osim"))
