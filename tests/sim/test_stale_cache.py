"""`drop_stale_cache`: numba's cache of a module goes when a file its kernels inline changes."""

from pathlib import Path

from flexbeam_sim.model.compiled import drop_stale_cache


def _cache_files(module: Path) -> list[Path]:
    cache = module.parent / '__pycache__'
    cache.mkdir(exist_ok=True)
    files = [cache / f'{module.stem}.kernel-12.py311.nbi',
             cache / f'{module.stem}.kernel-12.py311.0.nbc']
    for path in files:
        path.write_bytes(b'machine code')
    return files


def test_cache_is_kept_while_the_sources_are_unchanged_and_dropped_when_one_changes(
        tmp_path: Path) -> None:
    loop, inlined = tmp_path / 'loop.py', tmp_path / 'terms.py'
    loop.write_text('def run(): ...\n')
    inlined.write_text('def term(): return 1\n')
    other = tmp_path / '__pycache__' / 'terms.term-3.py311.nbi'
    files = _cache_files(loop)
    other.write_bytes(b'the inlined module keeps its own cache')
    drop_stale_cache(str(loop), str(inlined))  # no digest yet: the cache is of unknown sources
    assert not any(path.exists() for path in files)
    files = _cache_files(loop)
    drop_stale_cache(str(loop), str(inlined))
    assert all(path.exists() for path in files)
    inlined.write_text('def term(): return 2\n')  # only the inlined file changes
    drop_stale_cache(str(loop), str(inlined))
    assert not any(path.exists() for path in files)
    assert other.exists()
