# A user's yaml naming a module that does not exist.
name: no_such_module_anywhere:PLANT
