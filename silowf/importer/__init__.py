"""Dumps that silowf did not write: fields straight from them (``silowf fields DUMP…``) and run
directories made from them (``silowf import``)."""
