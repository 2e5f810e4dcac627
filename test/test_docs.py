"""The repository stands on its own: nothing it tracks points outside it, the thesis numbers the
code cites are all in docs/thesis.md, and the files the docs name exist."""
from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# Built from parts so that this file does not match itself.
OUTSIDE = ('..' + '/shared', '/' + 'work/')
TEXT_SUFFIXES = ('.py', '.md', '.txt', '.yaml', '.yml', '.json', '.xml', '.cfg', '.ini', '.toml',
                 '.msg', '.srv', '.sh', '.html', '')
_CITE = re.compile(r'\b(Eqs?|Equations?|Tables?|Figures?|[Ss]ections?|[Cc]hapter)\.? ?'
                   r'(\(?\d+(?:\.\d+)?\)?(?:\s*(?:,|-|–|/|and|to)\s*\(?\d+(?:\.\d+)?\)?)*)')
_KIND = {'eq': 'Eq', 'eqs': 'Eq', 'equation': 'Eq', 'equations': 'Eq', 'table': 'Table',
         'tables': 'Table', 'figure': 'Figure', 'figures': 'Figure', 'section': 'section',
         'sections': 'section', 'chapter': 'chapter'}


def _tracked() -> list[Path]:
    try:
        out = subprocess.run(['git', 'ls-files', '-z'], cwd=ROOT, capture_output=True,
                             check=True, timeout=30).stdout
    except (OSError, subprocess.CalledProcessError):
        pytest.skip('not a git checkout')
    return [ROOT / p for p in out.decode().split('\0') if p]


def _text_files() -> list[Path]:
    return [p for p in _tracked() if p.suffix in TEXT_SUFFIXES and p.is_file()
            and 'config/gait/' not in p.as_posix()]


def outside_references(paths: list[Path]) -> list[str]:
    """``file:line`` of every mention of a path outside the repository."""
    found = []
    for path in paths:
        try:
            lines = path.read_text(encoding='utf-8').splitlines()
        except UnicodeDecodeError:
            continue
        for i, line in enumerate(lines, 1):
            if any(o in line for o in OUTSIDE):
                name = path.relative_to(ROOT) if path.is_relative_to(ROOT) else path
                found.append(f'{name}:{i}: {line.strip()}')
    return found


def test_nothing_tracked_points_outside_the_repository():
    assert outside_references(_text_files()) == []


def test_the_check_sees_an_outside_reference(tmp_path: Path):
    bad, good = tmp_path / 'bad.md', tmp_path / 'good.md'
    bad.write_text('see ' + OUTSIDE[0] + '/notes/x.md\nand ' + OUTSIDE[1] + 'main\n',
                   encoding='utf-8')
    good.write_text('see docs/hardware.md and ../README.md\n', encoding='utf-8')
    assert len(outside_references([bad, good])) == 2


def thesis_citations(paths: list[Path]) -> set[str]:
    """Every "Eq 4.10", "Table 7.3", "Figure 6.5", "section 6.3", "chapter 4" cited, lists and
    ranges ("Eq 4.13-4.19", "Tables 4.1-4.9") by their named ends."""
    cites: set[str] = set()
    for path in paths:
        for m in _CITE.finditer(path.read_text(encoding='utf-8')):
            kind = _KIND[m.group(1).lower()]
            for num in re.findall(r'\d+(?:\.\d+)?', m.group(2)):
                if kind == 'chapter':
                    cites.add(f'chapter {num.split(".")[0]}')
                elif '.' in num and not re.fullmatch(r'\d+\.\d{3,}', num):
                    cites.add(f'{kind} {num}')
    return cites


def test_every_thesis_number_the_code_cites_is_in_docs_thesis():
    sources = [p for p in _text_files()
               if p.suffix in ('.py', '.yaml', '.msg', '.srv', '.md')
               and p.relative_to(ROOT).parts[0] in ('csea_ros', 'config', 'msg_defs', 'benchmarks')]
    table = (ROOT / 'docs' / 'thesis.md').read_text(encoding='utf-8')
    listed = set(re.findall(r'^\| ((?:Eq|Table|Figure|section|chapter) [\d.]+) \|', table, re.M))
    missing = sorted(thesis_citations(sources) - listed)
    assert not missing, f'cited in the code but not in docs/thesis.md: {missing}'
    assert 'Stuhlenmiller' in table and 'Darmstadt' in table and '2016' in table


def test_the_files_the_docs_name_exist():
    """A path in backticks in docs/ (``csea_ros/hardware/README.md``, ``docs/nodes/x.md``) is a
    file or folder of the repository."""
    roots = ('csea_ros/', 'docs/', 'config/', 'msg_defs/', 'test/', 'benchmarks/', 'scripts/')
    bad = []
    for page in sorted((ROOT / 'docs').rglob('*.md')):
        for ref in re.findall(r'`([A-Za-z0-9_./-]+)`', page.read_text(encoding='utf-8')):
            if ref.startswith(roots) and '*' not in ref and not (ROOT / ref).exists():
                bad.append(f'{page.relative_to(ROOT)}: {ref}')
    assert not bad, bad


def _node_modules() -> dict[str, Path]:
    import ast
    tree = ast.parse((ROOT / 'setup.py').read_text(encoding='utf-8'))
    for node in tree.body:
        if isinstance(node, ast.Assign) and getattr(node.targets[0], 'id', '') == 'EXECUTABLES':
            exes = ast.literal_eval(node.value)
            return {name: ROOT / (target.split(':')[0].replace('.', '/') + '.py')
                    for name, target in exes.items() if '.nodes.' in target}
    raise AssertionError('setup.py has no EXECUTABLES table')


@pytest.mark.parametrize('name', sorted(_node_modules()))
def test_every_node_has_its_page_and_a_short_module_summary(name: str):
    """The node's prose (topics, QoS, parameters, safe state) is on docs/nodes/<name>.md; the
    module opens with a summary of 3-8 lines that points to it."""
    import ast
    module = _node_modules()[name]
    page = ROOT / 'docs' / 'nodes' / f'{name}.md'
    assert page.is_file(), page
    assert f'csea_ros/nodes/{module.name}' in page.read_text(encoding='utf-8')
    doc = ast.get_docstring(ast.parse(module.read_text(encoding='utf-8'))) or ''
    assert 3 <= len(doc.splitlines()) <= 8, (module.name, len(doc.splitlines()))
    assert f'docs/nodes/{name}.md' in doc
    index = (ROOT / 'docs' / 'nodes' / 'README.md').read_text(encoding='utf-8')
    assert f'`docs/nodes/{name}.md`' in index
