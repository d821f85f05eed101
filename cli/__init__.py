"""vheval's command line: a thin Typer layer over the library (installed as ``vheval_cli``)."""
