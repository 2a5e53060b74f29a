"""What a person reads: the fit report, figures, sentences, the HTML page and the JSON files."""
