from igv.cli import main

main()
