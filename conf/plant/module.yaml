# A plant family given on the command line as plant=module:attribute (the dispatcher turns it
# into plant=module plant.name=module:attribute); the file itself names nothing.
name: ???
