"""The docs stay short enough to read and their links lead somewhere."""

import os
import re

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
LIMITS = {"guide.md": 450, "results.md": 250}


def test_the_guide_and_the_results_page_keep_their_length():
    for name, limit in LIMITS.items():
        with open(os.path.join(ROOT, "docs", name)) as f:
            assert len(f.read().splitlines()) <= limit, name


def test_every_relative_link_of_the_docs_and_the_readme_names_a_file_that_exists():
    pages = [os.path.join(ROOT, "README.md")]
    for folder, _, names in os.walk(os.path.join(ROOT, "docs")):
        pages += [os.path.join(folder, n) for n in names if n.endswith(".md")]
    for page in pages:
        with open(page) as f:
            text = f.read()
        for target in re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", text):
            if "://" in target:
                continue
            assert os.path.exists(os.path.join(os.path.dirname(page), target)), f"{page}: {target}"
