"""A sphinx-gallery image scraper for matplotlib Figures that pyplot does not manage.

spmkit's figure functions return ``matplotlib.figure.Figure`` objects (no
pyplot, so they are safe in servers and threads); the gallery shows every such
figure an example holds in a variable.
"""

from __future__ import annotations

from typing import Any


def scrape_figures(block: Any, block_vars: dict[str, Any], gallery_conf: dict[str, Any]) -> str:
    """Save the new Figure objects of the example's globals; their reST."""
    from matplotlib.figure import Figure
    from sphinx_gallery.scrapers import figure_rst

    shown = block_vars.setdefault("_spmkit_shown", set())
    paths = []
    for value in list(block_vars["example_globals"].values()):
        for fig in value if isinstance(value, list | tuple) else [value]:
            if isinstance(fig, Figure) and id(fig) not in shown and fig.canvas.manager is None:
                shown.add(id(fig))
                path = next(block_vars["image_path_iterator"])
                fig.savefig(path, dpi=110)
                paths.append(path)
    return figure_rst(paths, gallery_conf["src_dir"])
