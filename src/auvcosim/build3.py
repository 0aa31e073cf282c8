"""Build the project's FMI 3.0 FMUs reproducibly with pythonfmu3 (``build_fmus.py --fmi 3``).

The FMI 3.0 counterpart of :mod:`auvcosim.build`, for each FMU script under ``fmus3/``:

1. stage the script under a module name unique to its content (``<id>_<hash>.py``) beside a
   copy of the bundled code (``auvcosim.models``, ``auvcosim.fmi``, ``auvcosim.fmi3``: standard
   library and pythonfmu3 only) as the package ``auvcosim_<hash>``, with the script's
   ``from auvcosim.x import y`` lines pointed at it (:func:`auvcosim.build.rewrite_imports`);
2. build it with ``pythonfmu3.FmuBuilder``;
3. write the modelDescription.xml from the class's variable specification
   (:mod:`auvcosim.fmi3.description`) with an instantiationToken derived from the content;
4. add ``documentation/index.html``;
5. put the project's C FMI layer with its python backend (:mod:`auvcosim.fmi.layer`) in place of
   pythonfmu3's C++ wrapper (its ``binaries/`` and ``sources/``): the layer serves the FMU's Python
   class in ``resources/`` itself and checks every call (instantiation token, resources folder,
   value references, modes, FMU states and their serialized format);
6. repack the archive deterministically (sorted entries, fixed dates and permissions);
7. validate with ``fmpy.validation.validate_fmu``; any problem stops the build naming the FMU.

FMI 3.0 FMUs go to ``<out>/fmus3/<id>.fmu`` beside the FMI 2.0 ones in ``<out>/fmus/``; the model
identifier is the FMI 2.0 one (an importer tells them apart by ``fmiVersion``).
"""

import hashlib
import importlib.util
import re
import sys
import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path

from . import sources
from .build import BuildError, license_entries, platforms_from_env, rewrite_imports
from .fmi import layer as _layer

ROOT = sources.root()  # holds fmus/ and fmus3/ (the repository, or the wheel's copy)
PACKAGE = Path(__file__).resolve().parent
#: model identifier -> script, relative to the repository root (same identifiers as FMI 2.0)
FMU3_SOURCES: dict = {
    "AuvHeadingPlant": "fmus3/plant/AuvHeadingPlant.py",
    "RudderActuator": "fmus3/actuator/RudderActuator.py",
    "AttitudeController": "fmus3/controller/AttitudeController.py",
    "Auv6DofPlant": "fmus3/plant6dof/Auv6DofPlant.py",
    "ClimbGuidance": "fmus3/guidance/ClimbGuidance.py",
}
#: FMUs built only on request: the empty FMU of the controller's width (benchmark, build tests)
EXTRA_SOURCES = {"EmptyController3": "fmus3/empty/EmptyController3.py"}
BUNDLE_DIRS = ("models", "fmi", "fmi3")
BUNDLE = "auvcosim_bundle"
ZIP_DATE = (1980, 1, 1, 0, 0, 0)
_CLASS_LINE = re.compile(rb"^class (\w+)\(([^)]*\bFmi3Slave(?:Base)?\b[^)]*)\)\s*:", re.M)
#: ``from auvcosim.fmus2 import <Id>``: the FMI 2.0 FMU script of the model (auvcosim.build.FMU_SOURCES),
#: bundled as ``auvcosim_<hash>/fmus2/<Id>.py``; the package exists only inside an FMI 3.0 FMU
_FMI2_IMPORT = re.compile(rb"^from auvcosim[.]fmus2 import (\w+)", re.M)
#: the pure-Python modules of pythonfmu that the FMI 2.0 glue (auvcosim.fmi.base) imports at run time;
#: bundled as ``auvcosim_<hash>/_pythonfmu/`` (pythonfmu is MIT-licensed; its LICENSE goes with them)
PYTHONFMU_MODULES = ("_version.py", "default_experiment.py", "enums.py", "fmi2slave.py", "logmsg.py", "variables.py")
_PYTHONFMU_INIT = (
    b'"""The pure-Python part of pythonfmu that auvcosim.fmi.base needs (bundled by auvcosim.build3)."""\n\n'
    b"from ._version import __version__  # noqa: F401\n"
    b"from .enums import Fmi2Causality, Fmi2Initial, Fmi2Status, Fmi2Variability  # noqa: F401\n"
    b"from .fmi2slave import Fmi2Slave  # noqa: F401\n"
    b"from .variables import Boolean, Integer, Real, String  # noqa: F401\n"
)
_PYTHONFMU_IMPORT = re.compile(rb"^(\s*)from pythonfmu(?=[.\s])", re.M)


@dataclass
class BuiltFmu3:
    name: str
    path: Path
    token: str
    problems: list


def _bundle_files(fmi2_models=()):
    """The bundled package's files [(path under BUNDLE, bytes)]; ``fmi2_models``: FMI 2.0 scripts to add.

    With FMI 2.0 scripts, the bundle also holds pythonfmu's pure-Python modules as ``_pythonfmu``
    and the bundled ``fmi/*.py`` import it instead of an installed ``pythonfmu``, so that the FMU
    needs only the standard library (the FMI 2.0 glue's base class is pythonfmu's Fmi2Slave).
    """
    files = [
        (
            f"{BUNDLE}/__init__.py",
            b'"""Bundled copy of auvcosim.models, auvcosim.fmi and auvcosim.fmi3 under a build-unique name."""\n',
        )
    ]
    for sub in BUNDLE_DIRS:
        for f in sorted((PACKAGE / sub).glob("*.py")):
            data = f.read_bytes()
            if fmi2_models and sub == "fmi":
                data = _PYTHONFMU_IMPORT.sub(lambda m: m.group(1) + b"from " + BUNDLE.encode() + b"._pythonfmu", data)
            files.append((f"{BUNDLE}/{sub}/{f.name}", data))
    if fmi2_models:
        from .build import FMU_SOURCES

        files.append((f"{BUNDLE}/fmus2/__init__.py", b'"""The FMI 2.0 FMU scripts the FMI 3.0 FMU serves."""\n'))
        for model in fmi2_models:
            if model not in FMU_SOURCES:
                known = ", ".join(FMU_SOURCES)
                raise BuildError(f"auvcosim.fmus2.{model}: no FMI 2.0 FMU of that name; known: {known}")
            script = (ROOT / FMU_SOURCES[model]).read_bytes()
            files.append((f"{BUNDLE}/fmus2/{model}.py", rewrite_imports(script, BUNDLE)))
        import pythonfmu

        src = Path(pythonfmu.__file__).resolve().parent
        files.append((f"{BUNDLE}/_pythonfmu/__init__.py", _PYTHONFMU_INIT))
        for name in PYTHONFMU_MODULES:
            files.append((f"{BUNDLE}/_pythonfmu/{name}", (src / name).read_bytes()))
        lic = sorted(src.parent.glob("pythonfmu-*.dist-info/licenses/LICENSE")) + sorted(
            src.parent.glob("pythonfmu-*.dist-info/LICENSE")
        )
        if not lic:
            raise BuildError("pythonfmu's LICENSE was not found beside the installed package")
        files.append((f"{BUNDLE}/_pythonfmu/LICENSE", lic[0].read_bytes()))
    return files


def _source_hash(script_bytes, bundle):
    h = hashlib.sha256(b"fmi3\0" + script_bytes)
    for name, data in bundle:
        h.update(name.encode())
        h.update(data)
    return h.hexdigest()


def _write_zip(path, entries):
    tmp = path.with_name(path.name + ".partial")
    try:
        with zipfile.ZipFile(tmp, "w") as z:
            for name, data in sorted(entries):
                info = zipfile.ZipInfo(name, date_time=ZIP_DATE)
                info.compress_type = zipfile.ZIP_DEFLATED
                info.external_attr = 0o644 << 16
                info.create_system = 3
                z.writestr(info, data)
        tmp.replace(path)
    finally:
        if tmp.exists():
            tmp.unlink()


def _load_class(stage, module, name):
    """Import the staged script (its bundle package beside it) and return the FMU class."""
    sys.path.insert(0, str(stage))
    try:
        spec = importlib.util.spec_from_file_location(module, stage / f"{module}.py")
        mod = importlib.util.module_from_spec(spec)
        sys.modules[module] = mod
        spec.loader.exec_module(mod)
    finally:
        sys.path.remove(str(stage))
    cls = getattr(mod, name, None)
    if cls is None:
        raise BuildError(f"{name}: the script defines no class {name}")
    return cls


def script_for(name):
    """Path of the FMI 3.0 script of ``name`` (product or extra FMU); BuildError if unknown."""
    known = {**FMU3_SOURCES, **EXTRA_SOURCES}
    if name not in known:
        raise BuildError(f"{name}: unknown FMI 3.0 FMU; known: {', '.join(known)}")
    return ROOT / known[name]


def _prepare(name, script):
    """Check the script and compute what its FMU holds: (script, readme, hash, module, package, files)."""
    script = Path(script) if script is not None else script_for(name)
    if not script.is_file():
        raise BuildError(f"{name}: FMU script {script} not found")
    readme = script.parent / "readme.md"
    if not readme.is_file():
        raise BuildError(f"{name}: {readme} is missing (each FMU folder documents its equations)")
    script_bytes = script.read_bytes()
    m = _CLASS_LINE.search(script_bytes)
    if m is None or m.group(1).decode() != name:
        raise BuildError(
            f"{name}: {script} must declare 'class {name}(... Fmi3Slave ...):' on one line "
            "(pythonfmu3 finds the FMU class with that pattern)"
        )
    bundle = _bundle_files(tuple(m.decode() for m in _FMI2_IMPORT.findall(script_bytes)))
    shash = _source_hash(script_bytes, bundle)
    module = f"{name.lower()}_{shash[:12]}"
    package = f"auvcosim_{shash[:12]}"
    bundle = [(package + rel[len(BUNDLE) :], data.replace(BUNDLE.encode(), package.encode())) for rel, data in bundle]
    staged = rewrite_imports(script_bytes, package)
    if re.search(rb"\bauvcosim[.]", re.sub(rb"(?m)#.*$|\"\"\"[\s\S]*?\"\"\"", b"", staged)):
        raise BuildError(
            f"{name}: {script} refers to auvcosim other than by 'from auvcosim.x import y' lines; "
            "the FMU would depend on the installed package"
        )
    return script, readme, shash, module, package, [(f"{module}.py", staged)] + bundle


def _write_stage(stage, files):
    for rel, data in files:
        f = stage / rel
        f.parent.mkdir(parents=True, exist_ok=True)
        f.write_bytes(data)
    return stage


def _documentation_text(script, readme):
    """The readme of the FMI 3.0 FMU and, for a model served from an FMI 2.0 script, that FMU's readme
    (the equations), as documentation/index.html shows them."""
    text = readme.read_text("utf-8")
    models = _FMI2_IMPORT.findall(script.read_bytes())
    if models:
        from .build import FMU_SOURCES

        for model in models:
            fmi2_readme = (ROOT / FMU_SOURCES[model.decode()]).parent / "readme.md"
            body = fmi2_readme.read_text("utf-8").split("\n", 1)[-1]  # without its title line
            text += "\n\n## The model (as in the FMI 2.0 FMU " + model.decode() + ")\n\n" + body
    return text


def load_class3(name, script=None):
    """The FMU class of an FMI 3.0 script, imported from a staged bundle as the build sees it."""
    _, _, _, module, _, files = _prepare(name, script)
    if module in sys.modules:
        return getattr(sys.modules[module], name)
    with tempfile.TemporaryDirectory(prefix=f"auvcosim_load3_{name}_") as tmp:
        stage = _write_stage(Path(tmp) / "stage", files)
        return _load_class(stage, module, name)


def _state_identity(cls, stage, name):
    """(identity, whether the layer checks the AUVS format) of the states the FMU class serializes.

    A probe instance encodes its initial state: bytes with the AUVS magic carry the identity the
    layer then requires of every deserialized state (and must pass every check it makes, or the
    build stops); other bytes (a plain JSON encoder) are left to the class's decoder.
    """
    try:
        probe = cls(instance_name="build-probe", resources=str(stage))
        blob = bytes(cls._fmu_state_to_bytes(probe._get_fmu_state()))
    except Exception as exc:
        raise BuildError(f"{name}: encoding a probe state failed: {type(exc).__name__}: {exc}") from exc
    if blob[:4] != _layer.STATE_MAGIC or len(blob) < _layer.STATE_HEADER:
        return f"{name}:plain", False
    n = int.from_bytes(blob[6:8], "little")
    identity = blob[16 : 16 + n].decode("ascii", "replace")
    problem = _layer.state_problem(blob, identity)
    if problem:
        raise BuildError(f"{name}: the FMU's state encoder writes bytes the layer would refuse: {problem}")
    return identity, True


def _drop_wrapper3(name, entries):
    """The entries without pythonfmu3's C++ wrapper (its libraries and their sources)."""
    out = []
    for rel, data in entries:
        parts = rel.split("/")
        if parts[0] == "binaries":
            if len(parts) != 3 or parts[2].rsplit(".", 1)[0] != name:
                raise BuildError(f"{name}: unexpected file {rel} in pythonfmu3's binaries")
            continue
        if parts[0] == "sources":
            continue
        out.append((rel, data))
    return out


def build_fmu3(name, out_dir, validate=True, script=None, platforms=None):
    """Build one FMI 3.0 FMU into ``out_dir``; returns a :class:`BuiltFmu3`. Raises BuildError.

    Parameters
    ----------
    name : str
        Model identifier; also the name of the class in the script.
    out_dir : path
        Folder of the ``.fmu`` (created if needed).
    validate : bool
        Run ``fmpy.validation.validate_fmu`` and refuse the FMU on any problem.
    script : path, optional
        The FMU script (default: :func:`script_for`); its folder must hold ``readme.md``.
    platforms : tuple of str, optional
        Platforms of the C FMI layer (``linux64``, ``win64``; default :func:`auvcosim.build.platforms_from_env`).
    """
    import pythonfmu3
    from pythonfmu3 import FmuBuilder

    from .fmi3.description import PLACEHOLDER, documentation_html, model_description, to_bytes, token

    script, readme, shash, module, package, files = _prepare(name, script)
    platforms = tuple(platforms) if platforms is not None else platforms_from_env()
    for platform in platforms:  # before any work: a missing compiler is named at once
        try:
            _layer.compiler_for(platform)
        except _layer.LayerBuildError as exc:
            raise BuildError(f"{name}: {exc}") from None
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix=f"auvcosim_build3_{name}_") as tmp:
        tmp = Path(tmp)
        stage = _write_stage(tmp / "stage", files)
        raw = tmp / "raw"
        try:
            built = FmuBuilder.build_FMU(stage / f"{module}.py", dest=raw, project_files=[stage / package])
        except Exception as exc:  # pythonfmu3 raises bare exceptions; say which FMU failed
            raise BuildError(f"{name}: pythonfmu3 build failed: {type(exc).__name__}: {exc}") from exc
        cls = _load_class(stage, module, name)
        identity, state_check = _state_identity(cls, stage, name)
        with zipfile.ZipFile(built) as z:
            entries = [
                (i.filename, z.read(i.filename))
                for i in z.infolist()
                if not i.is_dir() and i.filename != "modelDescription.xml" and "__pycache__" not in i.filename
            ]
    entries = _drop_wrapper3(name, entries)
    tool = f"auvcosim build_fmus.py (pythonfmu3 {pythonfmu3.__version__}) source {shash[:16]}"
    md0 = to_bytes(model_description(cls, name, PLACEHOLDER, tool))
    doc = documentation_html(cls, name, _documentation_text(script, readme), md0)
    entries.append(("documentation/index.html", doc))
    # pythonfmu3 always; pythonfmu when its modules are bundled (the model FMUs' FMI 2.0 glue imports them)
    bundled = ("pythonfmu3", "pythonfmu") if any("/_pythonfmu/" in rel for rel, _ in files) else ("pythonfmu3",)
    missing = [d for d in bundled if f"{d} MIT" not in (cls.license or "")]
    if missing:
        raise BuildError(f"{name}: the license attribute {cls.license!r} does not name {', '.join(missing)}")
    entries += license_entries(bundled)
    tok = token(entries + [("modelDescription.xml", md0), ("layer", _layer.source_digest())])
    md = md0.replace(PLACEHOLDER.encode(), tok.encode())
    entries.append(("modelDescription.xml", md))
    try:
        spec = _layer.spec_from_model_description(md, identity, state_check, module, name)
        for platform in platforms:
            entries.append((_layer.binary_path(spec, platform), _layer.compile_layer(spec, platform)))
    except _layer.LayerBuildError as exc:
        raise BuildError(f"{name}: {exc}") from None
    path = out_dir / f"{name}.fmu"
    _write_zip(path, entries)
    problems = []
    if validate:
        from fmpy.validation import validate_fmu

        problems = list(validate_fmu(str(path)))
        if problems:
            path.unlink()
            raise BuildError(
                f"{name}: fmpy.validation.validate_fmu reports {len(problems)} problem(s): "
                + "; ".join(str(p) for p in problems)
            )
    return BuiltFmu3(name, path, tok, problems)


def build_all3(out_dir, names=None, validate=True, log=print, platforms=None):
    """Build every FMI 3.0 FMU (or ``names``) into ``out_dir``; returns {name: BuiltFmu3}."""
    result = {}
    for name in FMU3_SOURCES if names is None else names:
        fmu = build_fmu3(name, out_dir, validate=validate, platforms=platforms)
        log(f"{name} (FMI 3.0): {fmu.path} token {fmu.token}, validate_fmu: {len(fmu.problems)} problems")
        result[name] = fmu
    return result


#: where build_fmus.py refreshes the SSD folders of the FMI 3.0 and mixed systems (like ssp/ for FMI 2.0)
SSD3_FOLDER = ROOT / "ssp3"
#: values of ``build_fmus.py --fmi`` / ``auvcosim build --fmi``
FMI_CHOICES = ("2", "3", "all")


def add_fmi_option(parser):
    """Add ``--fmi {2,3,all}`` (which FMI versions to build; default all) to an argparse parser."""
    parser.add_argument(
        "--fmi",
        choices=FMI_CHOICES,
        default="all",
        help="FMI version of the FMUs and systems to build: 2 (fmus/, ssp/), 3 (fmus3/, ssp3/) or all (default)",
    )


def wants(args, version):
    """Whether the parsed ``--fmi`` option asks for FMI ``version`` (2 or 3)."""
    return getattr(args, "fmi", "all") in ("all", str(version))


def build_requested(args, out, log=print, ssd_folder=None, platforms=None):
    """The FMI 3.0 part of ``build_fmus.py``/``auvcosim build``: FMUs into ``out/fmus3``, systems into ``out/ssp3``.

    Does nothing unless ``--fmi`` is 3 or all. The mixed systems need the FMI 2.0 FMUs of
    ``out/fmus`` (built first with ``--fmi all``); with ``--fmi 3`` a mixed system whose FMI 2.0
    FMUs are not there is skipped with a message, the all-FMI 3.0 systems are always packed.
    """
    if not wants(args, 3):
        return {}
    out = Path(out)
    built = build_all3(out / "fmus3", log=log, platforms=platforms)
    if built:
        build_systems3(out, log=log, ssd_folder=ssd_folder, skip_missing_fmi2=getattr(args, "fmi", "all") == "3")
    return built


def build_systems3(out, log=print, ssd_folder=None, skip_missing_fmi2=False):
    """Pack the FMI 3.0 and mixed systems as ``out/ssp3/<name>.ssp`` (FMUs from out/fmus and out/fmus3).

    ``skip_missing_fmi2``: skip (with a message) a system whose FMI 2.0 FMUs are not in ``out/fmus``
    instead of stopping the build.
    """
    from .systems.fmi3 import systems3
    from .systems.sspwriter import pack_ssp, write_ssd_folder

    out = Path(out)
    paths = {}
    for name, spec in systems3().items():
        missing = list(
            dict.fromkeys(c.fmu for c in spec.components if c.fmi != 3 and not (out / "fmus" / c.fmu).is_file())
        )
        if skip_missing_fmi2 and missing:
            log(
                f"{name}: skipped, it needs the FMI 2.0 FMUs {', '.join(missing)} in {out / 'fmus'} "
                "(build them with --fmi 2 or --fmi all)"
            )
            continue
        try:
            path = pack_ssp(spec, {2: out / "fmus", 3: out / "fmus3"}, out / "ssp3" / f"{name}.ssp")
        except Exception as exc:
            raise BuildError(f"system {name}: {type(exc).__name__}: {exc}") from exc
        if ssd_folder is not None:
            target = Path(ssd_folder) / name
            if target.exists():
                import shutil

                shutil.rmtree(target)
            write_ssd_folder(spec, target)
        log(f"{name}: {path} ({len(spec.parameter_sets)} parameter sets, SSP {spec_version(spec)})")
        paths[name] = path
    return paths


def spec_version(spec):
    from .systems.sspwriter import ssp_version

    return ssp_version(spec)


def update_readmes3(log=print):
    """Rewrite the variable tables of ``fmus3/*/readme.md`` from the FMU classes (a test checks them)."""
    from .fmi3.description import render_readme

    for name, rel in FMU3_SOURCES.items():
        readme = (ROOT / rel).parent / "readme.md"
        readme.write_text(render_readme(readme.read_text("utf-8"), load_class3(name)), "utf-8")
        log(f"updated {readme}")


if __name__ == "__main__":
    if sys.argv[1:] != ["readmes"]:
        sys.exit("usage: python -m auvcosim.build3 readmes   (rewrites the variable tables of fmus3/*/readme.md)")
    update_readmes3()
