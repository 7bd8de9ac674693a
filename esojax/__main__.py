from esojax.cli import main

main()
