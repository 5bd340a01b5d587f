"""Start-up: the main command imports only what it needs. scipy (about 0.2 s to import) is for the
database build and the descriptors' root finding, not for making a walk; the writers' libraries
(pxr, pygltflib) are imported by the writers and readers that use them."""

import subprocess
import sys

from paths import FIXTURES, ROOT

_NUMPY_ITSELF = "import numpy\nnumpy_itself = set(sys.modules)"
"""Run first: what ``import numpy`` loads by itself is not the package's doing (numpy before 2.0
imports numpy.ma)."""
_LOADED = ("print(sorted({name.split('.')[0] for name in sys.modules} & {'scipy', 'pxr', 'pygltflib', 'multiprocessing'}"
           " | {'numpy.ma'} & set(sys.modules) - numpy_itself))")
"""The heavy modules loaded: scipy, the writers' libraries, numpy.ma (24 ms, which np.unique loads),
multiprocessing (11 ms with concurrent.futures: the executors of db build, sweep and validate)."""


def _loaded(script: str) -> str:
    done = subprocess.run([sys.executable, "-c", f"import sys\n{_NUMPY_ITSELF}\n{script}\n{_LOADED}"], cwd=ROOT,
                          capture_output=True, text=True, timeout=120, check=True)
    return done.stdout.strip().splitlines()[-1]


def test_importing_the_command_line_and_the_pipeline_loads_no_scipy_nor_writer():
    assert _loaded("import gaitexport.cli.main, gaitexport.pipeline") == "[]"


def test_the_main_command_on_lucy_loads_no_scipy(tmp_path):
    """Every default format written (glTF and USD: their libraries are loaded); scipy, numpy.ma and the
    executors' multiprocessing never."""
    script = (f"from gaitexport.cli.main import main\n"
              f"assert main([{str(FIXTURES / 'lucy.glb')!r}, '--step', '35', '--spacing', '4', '-q', "
              f"'-o', {str(tmp_path / 'lucy')!r}]) == 0")
    assert _loaded(script) == "['pxr', 'pygltflib']"


def test_the_program_ends_with_its_codes_and_its_files_whole(tmp_path):
    """``python -m gaitexport`` (:func:`gaitexport.cli.program.entry`: the last garbage collection skipped at the
    end): the assets written whole and exit 0; a missing input one line and exit 2."""
    run = [sys.executable, "-m", "gaitexport", str(FIXTURES / "lucy.glb"), "--step", "35", "--spacing", "4", "-q"]
    done = subprocess.run([*run, "-o", str(tmp_path / "lucy")], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0 and done.stderr == ""
    glb = (tmp_path / "lucy.glb").read_bytes()
    assert glb[:4] == b"glTF" and int.from_bytes(glb[8:12], "little") == len(glb)  # the header's length: whole
    assert (tmp_path / "lucy.usda").read_text(encoding="utf-8").startswith("#usda 1.0")
    missing = subprocess.run([sys.executable, "-m", "gaitexport", str(tmp_path / "none.glb"), "--step", "35"],
                             cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert missing.returncode == 2 and len(missing.stderr.splitlines()) == 1 and "none.glb" in missing.stderr


def test_a_missing_dependency_is_one_line_and_a_missing_module_of_ours_a_traceback(tmp_path):
    """An install without jsonschema_rs (a required dependency: None in sys.modules stops its import)
    ends in one line naming it, exit 2, when a document must be checked (a skeleton descriptor: the
    embedded database, known by its id, needs no check); a missing gaitexport module is a bug and keeps
    its traceback."""
    def run(blocked: str, *arguments: str) -> subprocess.CompletedProcess:
        script = (f"import sys\nsys.modules[{blocked!r}] = None\nfrom gaitexport.cli.main import main\n"
                  f"sys.exit(main({list(arguments)!r}))")
        return subprocess.run([sys.executable, "-c", script], cwd=ROOT, capture_output=True, text=True, timeout=120)

    missing = run("jsonschema_rs", str(FIXTURES / "lucy.json"), "--step", "35", "--spacing", "4", "-o", f"{tmp_path}/")
    assert missing.returncode == 2 and len(missing.stderr.splitlines()) == 1
    assert missing.stderr.startswith("gaitexport: error: the Python module jsonschema_rs is not installed")
    ours = run("gaitexport.studies.sweep", "sweep", str(FIXTURES / "lucy.json"), "--step", "35", "--spacing", "4")
    assert ours.returncode == 1 and "Traceback" in ours.stderr and "gaitexport.studies.sweep" in ours.stderr
