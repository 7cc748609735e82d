"""MkDocs hook: the site mirrors the repository, so every link the docs make into it is checked.

``docs/`` is the site's root; every other committed file (the experiments' index, reports and
results, the package's source, the configs) is added at its own repository path, the reports and
generated tables as pages, the rest as plain files. Links are written as they read on GitHub
(``../experiments/README.md`` from ``docs/``, ``../docs/cli.md`` from ``experiments/``); the hook
rewrites each one to its place in the site before MkDocs validates it, so ``mkdocs build --strict``
fails on a link to a file that is not in the repository. Checkpoints are known to the site (links to
them are checked) but not copied into it. The root README.md, whose name would make it a second
home page, is added as ``repository-readme.md``, so its links are checked too.
"""

from __future__ import annotations

import posixpath
import re
import subprocess
from pathlib import Path

from mkdocs.config.defaults import MkDocsConfig
from mkdocs.structure.files import File, Files, InclusionLevel
from mkdocs.structure.pages import Page

NOT_COPIED = (".zip", ".pt")  # trained weights: linked from the reports, too heavy for the site
README_PAGE = "repository-readme.md"  # where the root README.md sits in the site
LINK = re.compile(r"(!?\[[^\]]*\]\()([^)\s]+)(\))")  # [text](target) and ![alt](target)


def _root(config: MkDocsConfig) -> Path:
    """The repository's root: the folder of mkdocs.yml."""
    return Path(config.config_file_path).resolve().parent


def _repository_files(root: Path, docs: Path) -> list[str]:
    """Repository paths of the files git knows (tracked, or new and not ignored) outside ``docs/``."""
    try:
        listing = subprocess.run(["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
                                 cwd=root, capture_output=True, check=True).stdout.decode()
    except (OSError, subprocess.CalledProcessError) as error:
        raise RuntimeError(f"the docs mirror the repository's files and need git to list them ({error}); "
                           "build the site from a git checkout") from error
    docs_prefix = docs.relative_to(root).as_posix() + "/"
    return sorted(path for path in set(listing.split("\0"))
                  if path and not path.startswith(docs_prefix) and (root / path).is_file())


def on_files(files: Files, config: MkDocsConfig) -> Files:
    """``files`` plus every repository file outside docs/, each at its repository path."""
    root, docs = _root(config), Path(config.docs_dir).resolve()
    docs_prefix = docs.relative_to(root).as_posix() + "/"
    for path in _repository_files(root, docs):
        inclusion = InclusionLevel.EXCLUDED if path.endswith(NOT_COPIED) else InclusionLevel.NOT_IN_NAV
        files.append(File.generated(config, _site_uri(path, docs_prefix), abs_src_path=str(root / path),
                                    inclusion=inclusion))
    return files


def _site_uri(repository_path: str, docs_prefix: str) -> str:
    """Where a repository file sits in the site: docs/ pages at the root, the README beside them, the
    rest at their own path."""
    if repository_path == "README.md":
        return README_PAGE
    return repository_path.removeprefix(docs_prefix)


def on_page_markdown(markdown: str, page: Page, config: MkDocsConfig, files: Files) -> str:
    """The page's relative links, resolved from its file in the repository, pointed at the site's copies."""
    root, docs = _root(config), Path(config.docs_dir).resolve()
    docs_prefix = docs.relative_to(root).as_posix() + "/"
    source = Path(page.file.abs_src_path).resolve().relative_to(root).as_posix()
    page_dir = posixpath.dirname(page.file.src_uri)

    def rewrite(match: re.Match) -> str:
        target = match.group(2)
        path, hash_mark, anchor = target.partition("#")
        if not path or re.match(r"^[a-z][a-z0-9+.-]*:", path) or path.startswith("/"):
            return match.group(0)  # an anchor on this page, a URL, or an absolute link: MkDocs' own rules
        repository_path = posixpath.normpath(posixpath.join(posixpath.dirname(source), path))
        site_path = posixpath.relpath(_site_uri(repository_path, docs_prefix), page_dir or ".")
        return f"{match.group(1)}{site_path}{hash_mark}{anchor}{match.group(3)}"

    return LINK.sub(rewrite, markdown)
