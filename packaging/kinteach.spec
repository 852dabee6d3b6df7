# PyInstaller one-folder build of KinTeach: `make package` → dist/kinteach/kinteach
# Run from the repository root: pyinstaller --noconfirm packaging/kinteach.spec
from pathlib import Path

from PyInstaller.utils.hooks import collect_data_files, collect_dynamic_libs, collect_submodules, copy_metadata

ROOT = Path(SPECPATH).parent

# Every KinTeach module, so screens reached only through later imports are never missing.
hiddenimports = collect_submodules("kinteach_gui")
# The component self-test (`kinteach --smoke`) imports these by name.
hiddenimports += ["pyqtgraph", "pyqtgraph.opengl", "pinocchio", "coal", "fcl", "mujoco", "rosbags.rosbag2", "rosbags.rosbag1", "yaml", "OpenGL",
                  "rtde_control", "rtde_receive"]
hiddenimports += collect_submodules("rosbags")

datas = [(str(ROOT / "resources"), "resources")]
datas += collect_data_files("mujoco")
for distribution in ("kinteach", "PySide6-Essentials", "pyqtgraph", "numpy", "pin", "coal", "python-fcl",
                     "mujoco", "rosbags", "PyYAML", "platformdirs", "PyOpenGL", "ur-rtde"):
    datas += copy_metadata(distribution)

binaries = collect_dynamic_libs("cmeel") + collect_dynamic_libs("mujoco")

a = Analysis(
    [str(ROOT / "packaging" / "launcher.py")],
    pathex=[str(ROOT)],
    binaries=binaries,
    datas=datas,
    hiddenimports=hiddenimports,
    excludes=["tkinter", "pytest", "hypothesis", "importlinter", "PyInstaller"],
    noarchive=False,
)
pyz = PYZ(a.pure)
exe = EXE(
    pyz,
    a.scripts,
    [],
    exclude_binaries=True,
    name="kinteach",
    icon=str(ROOT / "resources" / "icons" / "kinteach-256.png"),
    console=True,
    strip=False,
    upx=False,
)
coll = COLLECT(exe, a.binaries, a.datas, strip=False, upx=False, name="kinteach")
