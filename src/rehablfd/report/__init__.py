"""Reports: figures (plots only draw, they compute nothing) and a self-contained HTML page."""
