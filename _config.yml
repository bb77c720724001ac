# Jupyter Book 1.x configuration (see DEVELOPERS.md: strict build, jupyter-book<2).
title: "thesis-rl: an executable reproduction"
author: "the thesis-rl developers, after T. Nagata (2022)"
copyright: "2026"
logo: ""
only_build_toc_files: true
exclude_patterns: [".venv/*", ".pytest_cache/*", "**/.pytest_cache/*", "_build/*", "README.md", "tests/*", "benchmarks/*", "data/*", "src/*", "**.ipynb_checkpoints"]

execute:
  # Cached, keyed on each notebook AND on the library (src/, data/, deps, scale): book/_ext/thesis_book.py
  # points the jupyter-cache at a folder named by that key, so a library change re-executes every chapter.
  execute_notebooks: cache
  # Per-notebook limit (seconds): a chapter that hangs fails the build instead of stalling it.
  timeout: 900
  allow_errors: false
  stderr_output: remove-warn

parse:
  myst_enable_extensions:
    - amsmath
    - dollarmath
    - colon_fence
    - deflist
    - substitution

bibtex_bibfiles:
  - book/bib/core.bib
  - book/bib/ppo.bib
  - book/bib/bandit.bib
  - book/bib/disentanglement.bib
  - book/bib/dyna_ppo.bib
bibtex_reference_style: author_year
bibtex_default_style: plain

sphinx:
  extra_extensions:
    - sphinx.ext.autodoc
    # MathJax 3 bundled with the build (pinned in pyproject.toml): math renders with no network
    - sphinx-mathjax-offline
  local_extensions:
    thesis_book: book/_ext
  config:
    # pages that read what other pages recorded: re-read and re-executed on every build, after
    # every other page
    thesis_book_always_reread: ["book/06b_scorecard", "book/00_preface"]
    html_context:
      # an explicit colour mode: without one the theme logs "Got invalid theme mode" on a first visit
      default_mode: auto
    # one number per caption, the thesis's ("Fig. 3.5 ·") or a separate label ("Extra 3.a ·"),
    # written in the caption: no book-wide "Fig. 12" beside it
    numfig: false
    autodoc_typehints: none
    autodoc_member_order: bysource
    autodoc_inherit_docstrings: false
    suppress_warnings: ["mystnb.unknown_mime_type"]
    nb_execution_raise_on_error: true
    nb_execution_show_tb: true
    html_show_copyright: false
    bibtex_reference_style: author_year

html:
  use_repository_button: false
  use_issues_button: false
  home_page_in_navbar: true
