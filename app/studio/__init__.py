"""`assist studio`: a local web page where a trainer fits a feedback profile to one person.

Pick a walk and a profile, watch the overlay video and hear the mix in sync with a timeline of
the cues, edit the profile in a form made from its schema, render it (`assist profile try` in a
background queue), compare two profiles A/B on one walk, and save the result as YAML. The server
(`server.py`, Starlette) listens on 127.0.0.1 unless told otherwise; the page (`static/`) is
plain HTML, CSS and JavaScript shipped in the package, with nothing fetched from the internet.
"""
