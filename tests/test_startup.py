"""Start-up: the main command imports only what it needs. scipy (about 0.2 s to import) is for the
database build and the descriptors' root finding, not for making a walk; the writers' libraries
(pxr, pygltflib) are imported by the writers and readers that use them."""

import subprocess
import sys

from paths import FIXTURES, ROOT

_LOADED = ("print(sorted({name.split('.')[0] for name in sys.modules} & {'scipy', 'pxr', 'pygltflib', 'multiprocessing'}"
           " | {'numpy.ma'} & set(sys.modules)))")
"""The heavy modules loaded: scipy, the writers' libraries, numpy.ma (24 ms, which np.unique loads),
multiprocessing (11 ms with concurrent.futures: the executors of db build, sweep and validate)."""


def _loaded(script: str) -> str:
    done = subprocess.run([sys.executable, "-c", f"import sys\n{script}\n{_LOADED}"], cwd=ROOT, capture_output=True,
                          text=True, timeout=120, check=True)
    return done.stdout.strip().splitlines()[-1]


def test_importing_the_command_line_and_the_pipeline_loads_no_scipy_nor_writer():
    assert _loaded("import gaitexport.cli, gaitexport.pipeline") == "[]"


def test_the_main_command_on_lucy_loads_no_scipy(tmp_path):
    """Every default format written (glTF and USD: their libraries are loaded); scipy, numpy.ma and the
    executors' multiprocessing never."""
    script = (f"from gaitexport.cli import main\n"
              f"assert main([{str(FIXTURES / 'lucy.glb')!r}, '--step', '35', '--spacing', '4', '-q', "
              f"'-o', {str(tmp_path / 'lucy')!r}]) == 0")
    assert _loaded(script) == "['pxr', 'pygltflib']"
