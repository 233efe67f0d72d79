"""A plan written down: plan.json and its table (`plan_document`, `table`, `write`), and the paper's figures."""

from planner.report.document import plan_document, table, write
from planner.report.figures import FILES, figures

__all__ = ["FILES", "figures", "plan_document", "table", "write"]
