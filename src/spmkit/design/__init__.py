"""Design synthesis: the SPM geometry to build for a required workspace, certified.

* :mod:`~spmkit.design.spec` -- the design problem (a TOML file: design variables, the
  workspace, the objective and the requirements);
* :mod:`~spmkit.design.workspace` -- the tilt-and-torsion workspace, its grid and boxes;
* :mod:`~spmkit.design.evaluate` -- the grid score the search climbs;
* :mod:`~spmkit.design.search` -- :func:`synthesize`: differential evolution, Nelder-Mead,
  then the proof;
* :mod:`~spmkit.design.certificate` -- the certificate over the continuous workspace.
"""

from .certificate import Certificate, Requirements, certify
from .search import DesignResult, pareto_front, synthesize
from .spec import DesignSpec, load_design, parse_design
from .workspace import Cells, Workspace

__all__ = ["Cells", "Certificate", "DesignResult", "DesignSpec", "Requirements", "Workspace",
           "certify", "load_design", "pareto_front", "parse_design", "synthesize"]
