"""Words and pictures for a person: tables (pandas) and figures (matplotlib, Agg backend)."""
