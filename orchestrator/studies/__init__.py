"""The sweep studies, one module each: its engine, its spec defaults and its report."""
