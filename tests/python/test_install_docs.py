"""The README's one apt line names exactly the Makefile's SYS_PKGS, and the CPU torch line is there."""
import pathlib
import re

ROOT = pathlib.Path(__file__).resolve().parents[2]


def test_readme_apt_line_matches_makefile():
    make = (ROOT / "Makefile").read_text()
    block = re.search(r"^SYS_PKGS\s*:=(.*?)(?<!\\)\n", make, flags=re.S | re.M).group(1)
    sys_pkgs = set(block.replace("\\", " ").split())
    readme = (ROOT / "README.md").read_text()
    install = readme[readme.index("## Install"):readme.index("## Two commands")]
    apt = re.search(r"sudo apt-get install (.*?)\npython3 -m venv", install, flags=re.S).group(1)
    assert set(apt.replace("\\", " ").split()) == sys_pkgs
    assert "ninja-build" in sys_pkgs  # make test-cpp configures with -G Ninja
    assert "pip install torch --index-url https://download.pytorch.org/whl/cpu" in install
    assert re.search(r"^pip install \.\s", install, flags=re.M)
