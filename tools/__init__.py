"""Tools of the book that are not part of the library (the browser check of ``make check``)."""
