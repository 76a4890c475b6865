"""Privacy audit of the bridge's source: it never touches masks or images, and positions have one gate.

The behaviour on a real broker is checked in test_bridge.py (every message of a scene) and
test_discovery.py (positions only when turned on); this reads the code, so a later change that
subscribes to masks or publishes coordinates elsewhere fails here first.
"""
import ast
from pathlib import Path

SOURCES = sorted((Path(__file__).resolve().parents[2] / "services" / "mqtt").glob("*.py"))
FORBIDDEN_NAMES = {"all_masks", "masks", "Masks", "MaskFrame", "unpack_masks", "pack_masks", "colour_models", "ColourModels",
                   "imencode", "imwrite", "VideoWriter", "cv2", "PIL", "numpy"}


def names(tree: ast.AST) -> set[str]:
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Name):
            out.add(node.id)
        elif isinstance(node, ast.Attribute):
            out.add(node.attr)
        elif isinstance(node, (ast.Import, ast.ImportFrom)):
            out |= {a.name.split(".")[0] for a in node.names} | ({node.module.split(".")[0]} if getattr(node, "module", None) else set())
    return out


def test_the_bridge_never_touches_masks_colour_or_images():
    assert len(SOURCES) >= 6
    for path in SOURCES:
        used = names(ast.parse(path.read_text())) & FORBIDDEN_NAMES
        assert not used, f"{path.name} uses {sorted(used)}"


def test_coordinates_are_read_only_behind_publish_positions():
    """The only code that reads a track's x/y/z is the branch under ``cfg.publish_positions``."""
    tree = ast.parse((SOURCES[0].parent / "home.py").read_text())
    readers = [n for n in ast.walk(tree) if (isinstance(n, ast.Attribute) and n.attr in ("x", "y", "z"))
               or (isinstance(n, ast.Constant) and n.value in ("x", "y", "z"))]  # tr.x, or a["x"] / {"x": ...}
    assert readers, "home.py reads no coordinates at all: the audit would prove nothing"
    gated = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "publish_positions" in ast.unparse(node.test):
            gated |= {id(n) for stmt in node.body for n in ast.walk(stmt)}
    assert all(id(n) in gated for n in readers), [ast.unparse(n) for n in readers if id(n) not in gated]
    for path in SOURCES:
        if path.name != "home.py":
            nodes = list(ast.walk(ast.parse(path.read_text())))
            used = ({n.attr for n in nodes if isinstance(n, ast.Attribute)} | {n.value for n in nodes if isinstance(n, ast.Constant)}) & {"x", "y", "z"}
            assert not used, f"{path.name} reads {sorted(used)}"
